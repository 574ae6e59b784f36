"""Policies that need no training: the rule-based stand-off baseline, single and fleet (``baselines``).
"""
