"""Studies: many independent trials (basins, uncertainty, cell-mapping tiles) on an executor.

Pure (never imports rclpy). :mod:`.engine` defines a study and runs it in-process, on a
``distributed.LocalCluster`` or on an existing Dask scheduler; :mod:`.store` keeps the results as Parquet
partitions plus a manifest. The studies themselves: :mod:`.mike_basin`, :mod:`.uncertainty`,
:mod:`.cellmap_tiles`.
"""
