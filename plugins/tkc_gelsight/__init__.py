"""GelSight Mini tactile sensor through plain OpenCV (no vendor SDK), and a replay sensor.

Sensors: ``gelsight_mini`` (:class:`tkc_gelsight.sensor.GelSightMini`) and ``replay``
(:class:`tkc_gelsight.replay.ReplaySensor`).
"""
