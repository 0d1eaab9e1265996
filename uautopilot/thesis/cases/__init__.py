"""The thesis case studies as runnable examples (each exposes ``report_rows()``)."""
