"""What a candidate view is worth: the paper's view uncertainty (``uncertainty``), the true error of a
view (``view_error``), the imagined views (``imagined``), the learned scorer and its features
(``scorer``) and the grid search over the uncertainty's weights (``grid_search``)."""
