"""``python -m pg_bringup.report RECORD_DIR``."""

from pg_bringup.report.cli import main

raise SystemExit(main())
