"""The browser pages: the local motion viewer (`python -m gesture.view`) and the live page that
`gesture.serve` serves beside its WebSocket (docs/viewer.md). The pages' scripts and styles are in
`static/` and travel in the wheel; nothing is fetched from the network."""
