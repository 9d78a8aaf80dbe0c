//! Figures (placeholder until the plotting module lands).
