"""The commands: live, report, paper, controllers, sweep (`drill_twin.cli` names them all)."""
