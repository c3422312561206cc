"""MuJoCo stand-in for the G1 upper body and its BrainCo hands."""
