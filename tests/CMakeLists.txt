# tests: see README.md
