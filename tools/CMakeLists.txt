# tools: see README.md
