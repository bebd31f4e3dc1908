"""handwalk: hand-position oriented humanoid walking control, simulated in Drake."""
