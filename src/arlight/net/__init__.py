"""Transport of LightModel messages between processes (WebSockets, binary messages)."""
