"""rosbag2-compatible MCAP bags: writing, reading, info."""
