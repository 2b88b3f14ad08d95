from placectl.cli.app import main

main()
