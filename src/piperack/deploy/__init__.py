"""Multi-host deployment: which node runs on which host, and the DDS settings that connect them."""
