"""Drawing: map figures with trajectories (draw), the environments' frames and live window
(render, window), and episode recordings with their HTML replay pages (recording,
replay_page).

Above the map format, the geometry, the crowd and the world, whose outputs it draws; the
environments, the benchmark's plots and replays import it.
"""
