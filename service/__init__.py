"""HTTP API that accepts simulation jobs and serves their results, see issue 'Service and worker'."""
