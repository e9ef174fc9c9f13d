from demcal.cli import main

main()
