#pragma once
// Headless OpenGL context for MuJoCo's renderer: EGL on Mesa's surfaceless platform (llvmpipe, no
// display needed), else OSMesa. Both libraries are opened at run time (dlopen), so a machine without
// one still runs with the other and neither is a link dependency.

#include <memory>
#include <string>

namespace pivot::sim::detail {

class GlContext {
 public:
  virtual ~GlContext() = default;
  /// Makes the context current on the calling thread.
  virtual void makeCurrent() = 0;
  /// Releases it from the calling thread (so another thread may make it current later).
  virtual void release() = 0;
  /// "egl" or "osmesa".
  virtual std::string backend() const = 0;
  /// A GL entry point of this context's library (core or extension), nullptr if it has none.
  virtual void* procAddress(const char* name) const = 0;
  /// Sets the minification filter of the 2D textures @p ids (current context): GL_LINEAR_MIPMAP_LINEAR if
  /// @p trilinear, else GL_LINEAR_MIPMAP_NEAREST. @throws SimError if the GL entry points are missing.
  void setMinificationFilter(const unsigned* ids, int count, bool trilinear) const;
};

/// Creates a context able to render offscreen buffers up to @p width × @p height.
/// The choice is $PIVOT_SIM_GL ("egl" or "osmesa") if set, else EGL then OSMesa.
/// @throws SimError naming what each backend reported.
std::unique_ptr<GlContext> createHeadlessContext(int width, int height);

}  // namespace pivot::sim::detail
