# client: see README.md
