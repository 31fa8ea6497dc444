"""``python -m mission`` is the ``ropescout`` command."""

from mission.cli import main

raise SystemExit(main())
