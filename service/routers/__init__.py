"""The API's routers, one per resource: cases, sweeps, results (metrics, analysis, frames), artifacts
(files and previews), presets, health. Each route is thin: it takes its dependencies (service.deps),
calls one function of the service and returns a schema; errors are raised as problems."""
