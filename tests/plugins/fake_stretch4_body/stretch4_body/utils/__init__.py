"""stretch4_body.utils (double)."""
