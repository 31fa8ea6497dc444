"""``python -m mission`` is the ``ropescout`` command."""

from mission.tools.cli import main

raise SystemExit(main())
