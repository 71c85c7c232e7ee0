from aerocomm_cli.cli import main

main()
