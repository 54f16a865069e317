"""World <-> end-effector frame processing: pure batched functions (:mod:`.frames`), LeRobot
processor steps registered under ``equicontact/`` (:mod:`.steps`), and the deployment pipelines
for the simulator and real arms (:mod:`.env_processors`).
"""
