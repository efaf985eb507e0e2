"""Sweep output folders -> the paper's tables (Markdown, CSV) and figures (PNG)."""
