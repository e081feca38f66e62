"""The planner: the report's potential field, exploration, and the mission sequencer."""
