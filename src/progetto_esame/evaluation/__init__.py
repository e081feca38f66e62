"""Measuring the system against ground truth: map agreement, pose errors."""
