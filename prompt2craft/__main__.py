"""``python -m prompt2craft``: the command line (see ``prompt2craft.cli``)."""

from prompt2craft.cli import main

raise SystemExit(main())
