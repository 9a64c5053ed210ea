// Replaced by the metrics sources (issue 6).
