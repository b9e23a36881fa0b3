"""The paper's experiments, each one command that writes tables (Markdown + CSV), plots and a
recording: ``rockgrasp experiment table1`` (k-NN vs planner, Table 1), ..."""
