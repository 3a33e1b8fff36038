"""What a run leaves: summary.json and its findings, the output folders written all or
nothing, the MCAP recording."""
