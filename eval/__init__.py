"""Evaluation: metric functions over a stage's artifacts and a scan's ground truth, and report writing.

eval/ never imports the method it judges: it reads artifacts (Parquet, JSON) and gt/ only.
"""
