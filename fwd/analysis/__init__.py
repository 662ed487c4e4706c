"""Analysis: path estimation (Appendix A), features (section 4.1-4.2), classification."""
