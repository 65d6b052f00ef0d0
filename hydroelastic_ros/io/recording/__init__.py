"""MCAP recordings: writer, reader, rosbag2 conventions, run metadata, writer thread."""
