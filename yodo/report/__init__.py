"""The paper's tables and figures, made from the trial records alone."""
