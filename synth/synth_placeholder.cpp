// Replaced by the generator sources (issue 3).
