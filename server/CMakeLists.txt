# server: see README.md
