"""The studio: a local web page to sketch terrain and plan flights (issue 16)."""
