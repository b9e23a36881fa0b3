"""``python -m rockgrasp_drake.cli``: the ``rockgrasp`` command."""

from rockgrasp_drake.cli import main

raise SystemExit(main())
