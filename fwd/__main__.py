from fwd.cli import main

raise SystemExit(main())
