"""Recording, review and replay of runs as rosbag2-compatible MCAP files."""
