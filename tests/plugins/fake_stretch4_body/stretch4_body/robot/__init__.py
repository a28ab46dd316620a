"""stretch4_body.robot (double)."""
