"""The Pipeline layer: strategies, repair, cache, results, exports and ``Pipeline`` itself. Import
each from its module (``prompt2craft.pipeline.pipeline``, ``.result``, ``.strategies``, …); the
package exports nothing, so importing one module does not import them all."""
