"""Libraries the commands share: batch runs, recording, runs read back, live sessions."""
