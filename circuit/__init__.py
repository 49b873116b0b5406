"""gfonet's float model of the Xia-Wang-Fok grasping-force network (IEEE T-RA 2004)."""
