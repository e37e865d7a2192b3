"""Experiments (scenarios x variants x grid x seeds on processes or Ray) and their reports."""
