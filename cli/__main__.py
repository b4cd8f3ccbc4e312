from interarea.main import main

raise SystemExit(main())
