#include "render/osmesa_context.hpp"

#include <GL/osmesa.h>

#include <stdexcept>
#include <string>
#include <vector>

// GLEW's GLX look-ups, answered by OSMesa (RENDERING.md). GLEW resolves every GL entry point
// through glXGetProcAddressARB; the definitions here take precedence over libGLX's because the
// executable is searched first. glxewInit would query GLX extensions of an X display; there is
// none, and VTK needs none of them.
extern "C" {
using HopperGenericProc = void (*)();
HopperGenericProc glXGetProcAddressARB(const unsigned char* name) {
  return OSMesaGetProcAddress(reinterpret_cast<const char*>(name));
}
HopperGenericProc glXGetProcAddress(const unsigned char* name) {
  return OSMesaGetProcAddress(reinterpret_cast<const char*>(name));
}
unsigned int glxewInit() { return 0; }  // GLEW_OK
}

namespace hopper {
namespace {

// One per thread (STYLE.md 7: no shared render state): an OSMesa context is current in one
// thread at a time, so each rendering thread owns its own.
struct ThreadContext {
  OSMesaContext context = nullptr;
  std::vector<unsigned char> buffer;  // RGBA, the default framebuffer VTK finally blits into
  ThreadContext() = default;
  ThreadContext(const ThreadContext&) = delete;
  ThreadContext& operator=(const ThreadContext&) = delete;
  ~ThreadContext() {
    if (context) OSMesaDestroyContext(context);
  }
};

thread_local ThreadContext t_context;

}  // namespace

void make_offscreen_current(int width, int height) {
  if (width <= 0 || height <= 0) {
    throw std::runtime_error("off-screen context: size " + std::to_string(width) + " x " +
                             std::to_string(height) + " is not positive");
  }
  ThreadContext& t = t_context;
  if (!t.context) {
    const int attributes[] = {OSMESA_FORMAT,
                              OSMESA_RGBA,
                              OSMESA_DEPTH_BITS,
                              24,
                              OSMESA_STENCIL_BITS,
                              8,
                              OSMESA_ACCUM_BITS,
                              0,
                              OSMESA_PROFILE,
                              OSMESA_CORE_PROFILE,
                              OSMESA_CONTEXT_MAJOR_VERSION,
                              3,
                              OSMESA_CONTEXT_MINOR_VERSION,
                              2,
                              0};
    t.context = OSMesaCreateContextAttribs(attributes, nullptr);
    if (!t.context) {
      throw std::runtime_error("OSMesa could not create a core profile 3.2 context");
    }
  }
  t.buffer.assign(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4, 0);
  if (!OSMesaMakeCurrent(t.context, t.buffer.data(), GL_UNSIGNED_BYTE, width, height)) {
    throw std::runtime_error("OSMesa could not make its context current on a " +
                             std::to_string(width) + " x " + std::to_string(height) + " buffer");
  }
}

std::string offscreen_renderer() {
  make_offscreen_current(16, 16);
  const auto text = [](GLenum what) {
    const GLubyte* s = glGetString(what);
    return s ? std::string(reinterpret_cast<const char*>(s)) : std::string("?");
  };
  return text(GL_RENDERER) + ", OpenGL " + text(GL_VERSION);
}

}  // namespace hopper
