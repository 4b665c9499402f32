"""``python -m usm_qp.cli``: the same as the ``usm-qp`` command."""

from usm_qp.cli import main

raise SystemExit(main())
