"""What a run leaves and how it is read: its folder (``run_folder``), the summary tables
(``summary``), the figures (``figures``) and the interactive 3D view (``view3d``)."""
