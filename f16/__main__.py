"""``python -m f16 reproduce ...``."""

from .cli import main

raise SystemExit(main())
