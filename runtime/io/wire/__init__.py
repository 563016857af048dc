"""motorik.runtime.io.wire: The network face of the runtime: key expressions, payload schemas, safe Zenoh sessions, commands (RPC) and their body limits, a robot's bus."""
