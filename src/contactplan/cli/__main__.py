"""``python -m contactplan.cli``: the ``contactplan`` command."""

from contactplan.cli import main

raise SystemExit(main())
