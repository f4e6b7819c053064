"""The paper's tabulated one-step prediction-map controller: the blocks of its Figure 3."""
