#include "gl_context.hpp"

#include <pivot/sim/simulation.hpp>

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

namespace pivot::sim::detail {
namespace {

template <typename F>
F symbol(void* library, const char* name) {
  return reinterpret_cast<F>(dlsym(library, name));
}

class EglContext final : public GlContext {
 public:
  EglContext() {
    // Opened locally first: MuJoCo's GL loader picks eglGetProcAddress whenever the process exports it,
    // so libEGL becomes global only once an EGL context works.
    library_ = dlopen("libEGL.so.1", RTLD_NOW | RTLD_LOCAL);
    if (!library_) throw SimError(std::string("EGL: ") + dlerror());
    try {
      init();
    } catch (...) {
      dlclose(library_);
      throw;
    }
    // RTLD_GLOBAL now: MuJoCo's GL loader looks eglGetProcAddress up in the process.
    if (!dlopen("libEGL.so.1", RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL)) throw SimError("EGL: cannot export libEGL");
  }

  void init() {
    auto getProcAddress = symbol<PFNEGLGETPROCADDRESSPROC>(library_, "eglGetProcAddress");
    getProcAddress_ = getProcAddress;
    getDisplay_ = symbol<PFNEGLGETDISPLAYPROC>(library_, "eglGetDisplay");
    initialize_ = symbol<PFNEGLINITIALIZEPROC>(library_, "eglInitialize");
    chooseConfig_ = symbol<PFNEGLCHOOSECONFIGPROC>(library_, "eglChooseConfig");
    bindApi_ = symbol<PFNEGLBINDAPIPROC>(library_, "eglBindAPI");
    createContext_ = symbol<PFNEGLCREATECONTEXTPROC>(library_, "eglCreateContext");
    makeCurrent_ = symbol<PFNEGLMAKECURRENTPROC>(library_, "eglMakeCurrent");
    destroyContext_ = symbol<PFNEGLDESTROYCONTEXTPROC>(library_, "eglDestroyContext");
    terminate_ = symbol<PFNEGLTERMINATEPROC>(library_, "eglTerminate");
    getError_ = symbol<PFNEGLGETERRORPROC>(library_, "eglGetError");
    if (!getProcAddress || !getDisplay_ || !initialize_ || !chooseConfig_ || !bindApi_ || !createContext_ ||
        !makeCurrent_ || !destroyContext_ || !terminate_ || !getError_) {
      throw SimError("EGL: libEGL.so.1 lacks core entry points");
    }
    // Mesa's surfaceless platform renders with llvmpipe (or a GPU) without any display server.
    auto getPlatformDisplay =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(getProcAddress("eglGetPlatformDisplayEXT"));
    if (getPlatformDisplay) display_ = getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (display_ == EGL_NO_DISPLAY) display_ = getDisplay_(EGL_DEFAULT_DISPLAY);
    if (display_ == EGL_NO_DISPLAY) throw SimError("EGL: no display");
    EGLint major = 0, minor = 0;
    if (!initialize_(display_, &major, &minor)) throw SimError("EGL: eglInitialize failed: " + error());
    const EGLint config_attributes[] = {EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_DEPTH_SIZE, 24,
                                        EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (!chooseConfig_(display_, config_attributes, &config, 1, &count) || count < 1) {
      // Surfaceless displays may offer configs without colour buffers only; any OpenGL config will do,
      // since MuJoCo renders into its own framebuffer object.
      const EGLint any[] = {EGL_SURFACE_TYPE, EGL_DONT_CARE, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
      if (!chooseConfig_(display_, any, &config, 1, &count) || count < 1) {
        terminate_(display_);
        throw SimError("EGL: no OpenGL config: " + error());
      }
    }
    if (!bindApi_(EGL_OPENGL_API)) {
      terminate_(display_);
      throw SimError("EGL: eglBindAPI(OpenGL) failed: " + error());
    }
    context_ = createContext_(display_, config, EGL_NO_CONTEXT, nullptr);  // compatibility profile
    if (context_ == EGL_NO_CONTEXT) {
      terminate_(display_);
      throw SimError("EGL: eglCreateContext failed: " + error());
    }
    makeCurrent();
  }
  ~EglContext() override {
    makeCurrent_(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    destroyContext_(display_, context_);
    // No eglTerminate: the display is one per process, shared by every Simulation's context; terminating
    // it here would invalidate the others. The library stays loaded: MuJoCo keeps GL function pointers
    // resolved through it.
  }
  void makeCurrent() override {
    if (!makeCurrent_(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      throw SimError("EGL: eglMakeCurrent failed: " + error());
    }
  }
  void release() override { makeCurrent_(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }
  std::string backend() const override { return "egl"; }
  // Mesa's EGL gives core entry points too (EGL_KHR_get_all_proc_addresses).
  void* procAddress(const char* name) const override { return reinterpret_cast<void*>(getProcAddress_(name)); }

 private:
  std::string error() const { return "0x" + [](EGLint e) { char b[16]; std::snprintf(b, sizeof b, "%x", e); return std::string(b); }(getError_()); }

  void* library_ = nullptr;
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  PFNEGLGETDISPLAYPROC getDisplay_ = nullptr;
  PFNEGLINITIALIZEPROC initialize_ = nullptr;
  PFNEGLCHOOSECONFIGPROC chooseConfig_ = nullptr;
  PFNEGLBINDAPIPROC bindApi_ = nullptr;
  PFNEGLCREATECONTEXTPROC createContext_ = nullptr;
  PFNEGLMAKECURRENTPROC makeCurrent_ = nullptr;
  PFNEGLDESTROYCONTEXTPROC destroyContext_ = nullptr;
  PFNEGLTERMINATEPROC terminate_ = nullptr;
  PFNEGLGETERRORPROC getError_ = nullptr;
  PFNEGLGETPROCADDRESSPROC getProcAddress_ = nullptr;
};

class OsMesaContext final : public GlContext {
 public:
  OsMesaContext(int width, int height) : width_(width), height_(height) {
    library_ = dlopen("libOSMesa.so.8", RTLD_NOW | RTLD_GLOBAL);
    if (!library_) library_ = dlopen("libOSMesa.so", RTLD_NOW | RTLD_GLOBAL);
    if (!library_) throw SimError(std::string("OSMesa: ") + dlerror());
    using CreateFn = OSMesaContext (*)(GLenum, GLint, GLint, GLint, OSMesaContext);
    using MakeCurrentFn = GLboolean (*)(OSMesaContext, void*, GLenum, GLsizei, GLsizei);
    using DestroyFn = void (*)(OSMesaContext);
    auto create = symbol<CreateFn>(library_, "OSMesaCreateContextExt");
    getProcAddress_ = symbol<GetProcAddressFn>(library_, "OSMesaGetProcAddress");
    makeCurrent_ = symbol<MakeCurrentFn>(library_, "OSMesaMakeCurrent");
    destroy_ = symbol<DestroyFn>(library_, "OSMesaDestroyContext");
    if (!create || !makeCurrent_ || !destroy_) throw SimError("OSMesa: missing entry points");
    context_ = create(OSMESA_RGBA, 24, 8, 0, nullptr);
    if (!context_) throw SimError("OSMesa: OSMesaCreateContextExt failed");
    buffer_.resize(static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * 4);
    makeCurrent();
  }
  ~OsMesaContext() override { destroy_(context_); }
  void makeCurrent() override {
    if (!makeCurrent_(context_, buffer_.data(), GL_UNSIGNED_BYTE, width_, height_)) {
      throw SimError("OSMesa: OSMesaMakeCurrent failed");
    }
  }
  // OSMesa has no portable "release"; binding to another thread rebinds it.
  void release() override {}
  std::string backend() const override { return "osmesa"; }
  void* procAddress(const char* name) const override {
    return getProcAddress_ ? reinterpret_cast<void*>(getProcAddress_(name)) : nullptr;
  }

 private:
  void* library_ = nullptr;
  OSMesaContext context_ = nullptr;
  int width_, height_;
  std::vector<unsigned char> buffer_;
  GLboolean (*makeCurrent_)(OSMesaContext, void*, GLenum, GLsizei, GLsizei) = nullptr;
  void (*destroy_)(OSMesaContext) = nullptr;
  using GetProcAddressFn = OSMESAproc (*)(const char*);
  GetProcAddressFn getProcAddress_ = nullptr;
};

}  // namespace

void GlContext::setMinificationFilter(const unsigned* ids, int count, bool trilinear) const {
  using BindTexture = void (*)(GLenum, GLuint);
  using TexParameteri = void (*)(GLenum, GLenum, GLint);
  auto bind = reinterpret_cast<BindTexture>(procAddress("glBindTexture"));
  auto parameter = reinterpret_cast<TexParameteri>(procAddress("glTexParameteri"));
  if (!bind || !parameter) throw SimError(backend() + ": no glBindTexture / glTexParameteri");
  for (int i = 0; i < count; ++i) {
    bind(GL_TEXTURE_2D, ids[i]);
    parameter(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, trilinear ? GL_LINEAR_MIPMAP_LINEAR : GL_LINEAR_MIPMAP_NEAREST);
  }
  bind(GL_TEXTURE_2D, 0);
}

std::unique_ptr<GlContext> createHeadlessContext(int width, int height) {
  const char* forced = std::getenv("PIVOT_SIM_GL");
  const std::string choice = forced ? forced : "";
  std::string report;
  if (choice.empty() || choice == "egl") {
    try {
      return std::make_unique<EglContext>();
    } catch (const SimError& e) {
      report += std::string(e.what()) + "; ";
      if (std::getenv("PIVOT_SIM_GL_DEBUG")) std::fprintf(stderr, "pivot sim: %s\n", e.what());
    }
  }
  if (choice.empty() || choice == "osmesa") {
    try {
      return std::make_unique<OsMesaContext>(width, height);
    } catch (const SimError& e) {
      report += std::string(e.what()) + "; ";
    }
  }
  throw SimError("no headless OpenGL context (PIVOT_SIM_GL='" + choice + "'): " + report);
}

}  // namespace pivot::sim::detail
