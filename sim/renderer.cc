#include "sim/renderer.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/gl.h>
#include <GL/glext.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>

namespace cubreach::sim {

namespace {

constexpr double kPi = std::numbers::pi;

// ---------------------------------------------------------------------------------------------
// EGL: one display per process, shared by every renderer and terminated with the last one
// (eglTerminate would otherwise pull the display from under the other renderers).

struct SharedDisplay {
  std::mutex mutex;
  EGLDisplay display{EGL_NO_DISPLAY};
  std::string platform;
  int users{0};
};
SharedDisplay& Shared() {
  static SharedDisplay shared;
  return shared;
}

std::string EglError(const char* what) {
  return fmt::format("{} failed (EGL error 0x{:x})", what, static_cast<unsigned>(eglGetError()));
}

bool HasExtension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = std::strstr(list, name); p != nullptr; p = std::strstr(p + 1, name)) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

EGLDisplay TryInitialise(EGLDisplay display) {
  if (display == EGL_NO_DISPLAY) return EGL_NO_DISPLAY;
  EGLint major = 0, minor = 0;
  if (eglInitialize(display, &major, &minor) != EGL_TRUE) return EGL_NO_DISPLAY;
  return display;
}

EGLDisplay OpenDisplay(std::string* platform) {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  const char* forced = std::getenv("CUBREACH_EGL_PLATFORM");
  const std::string want = forced != nullptr ? forced : "";
  std::string tried;
  if ((want.empty() || want == "surfaceless") &&
      HasExtension(client, "EGL_MESA_platform_surfaceless")) {
    EGLDisplay d = TryInitialise(
        eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr));
    if (d != EGL_NO_DISPLAY) {
      *platform = "surfaceless";
      return d;
    }
    tried += " surfaceless";
  }
  if ((want.empty() || want == "device") && HasExtension(client, "EGL_EXT_platform_device")) {
    std::array<EGLDeviceEXT, 8> devices{};
    EGLint count = 0;
    // An extension function: not exported by libEGL, looked up at run time.
    const auto query_devices =
        reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    if (query_devices != nullptr &&
        query_devices(static_cast<EGLint>(devices.size()), devices.data(), &count) == EGL_TRUE) {
      for (EGLint i = 0; i < count; ++i) {
        EGLDisplay d = TryInitialise(eglGetPlatformDisplay(
            EGL_PLATFORM_DEVICE_EXT, devices[static_cast<std::size_t>(i)], nullptr));
        if (d != EGL_NO_DISPLAY) {
          *platform = fmt::format("device {}", i);
          return d;
        }
      }
    }
    tried += " device";
  }
  if (want.empty() || want == "default") {
    EGLDisplay d = TryInitialise(eglGetDisplay(EGL_DEFAULT_DISPLAY));
    if (d != EGL_NO_DISPLAY) {
      *platform = "default";
      return d;
    }
    tried += " default";
  }
  throw std::runtime_error(
      fmt::format("no usable EGL display (tried:{}{}); headless rendering needs Mesa's EGL "
                  "(Debian: libegl-mesa0, libgl1-mesa-dri)",
                  tried.empty() ? " none" : tried,
                  want.empty() ? "" : fmt::format(", forced by CUBREACH_EGL_PLATFORM={}", want)));
}

EGLDisplay AcquireDisplay(std::string* platform) {
  SharedDisplay& s = Shared();
  std::lock_guard lock(s.mutex);
  if (s.users == 0) s.display = OpenDisplay(&s.platform);
  ++s.users;
  *platform = s.platform;
  return s.display;
}

void ReleaseDisplay() {
  SharedDisplay& s = Shared();
  std::lock_guard lock(s.mutex);
  if (--s.users == 0) {
    eglTerminate(s.display);
    eglReleaseThread();
    s.display = EGL_NO_DISPLAY;
  }
}

// ---------------------------------------------------------------------------------------------
// Meshes: unit shapes centred at the origin, scaled per draw.

struct Vertex {
  float p[3];
  float n[3];
};

struct MeshData {
  std::vector<Vertex> vertices;
  std::vector<std::uint32_t> indices;
  void Add(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    vertices.push_back(
        {{static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())},
         {static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z())}});
  }
  /// Adds a triangle wound counter-clockwise seen from outside (the meshes are convex).
  void Triangle(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    auto P = [&](std::uint32_t i) {
      const Vertex& v = vertices[i];
      return Eigen::Vector3d(v.p[0], v.p[1], v.p[2]);
    };
    auto N = [&](std::uint32_t i) {
      const Vertex& v = vertices[i];
      return Eigen::Vector3d(v.n[0], v.n[1], v.n[2]);
    };
    const Eigen::Vector3d face = (P(b) - P(a)).cross(P(c) - P(a));
    if (face.dot(N(a) + N(b) + N(c)) < 0.0) std::swap(b, c);
    indices.insert(indices.end(), {a, b, c});
  }
};

/// A unit sphere of `stacks` × `slices` quads, or its upper half (z ≥ 0, `stacks` / 2 of them)
/// for a capsule's end, whose lower half lies inside the capsule's cylinder.
MeshData SphereMesh(int stacks, int slices, bool upper_half_only = false) {
  MeshData m;
  const int rows = upper_half_only ? stacks / 2 : stacks;
  for (int i = 0; i <= rows; ++i) {
    const double theta = kPi * i / stacks;
    for (int j = 0; j <= slices; ++j) {
      const double phi = 2 * kPi * j / slices;
      const Eigen::Vector3d p(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                              std::cos(theta));
      m.Add(p, p);
    }
  }
  const auto idx = [&](int i, int j) { return static_cast<std::uint32_t>(i * (slices + 1) + j); };
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < slices; ++j) {
      if (i > 0) m.Triangle(idx(i, j), idx(i + 1, j), idx(i, j + 1));
      if (i < stacks - 1) m.Triangle(idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1));
    }
  }
  return m;
}

/// Sphere tessellations, coarse to fine (stacks, slices). A sphere is drawn with the coarsest
/// whose outline stays within a tolerance of the true circle; the finest is the one all spheres
/// had before (950 triangles for a marker of 8 px radius; llvmpipe's time per frame followed
/// the triangle count).
constexpr std::array<std::array<int, 2>, 5> kSphereDetail{
    {{6, 8}, {8, 12}, {10, 16}, {14, 22}, {18, 28}}};

/// What vision measures (the ball and the markers) keeps its outline within a tenth of a pixel;
/// the robot's links, whose outlines only hide things, within a pixel.
double OutlineTolerancePx(ShapeRole role) {
  return role == ShapeRole::kBall || role == ShapeRole::kMarker ? 0.1 : 1.0;
}

/// The tessellation level for a sphere of `radius_px` in the image: an inscribed polygon of n
/// sides falls short of the circle by radius · (1 − cos(π / n)).
std::size_t SphereDetailFor(double radius_px, double tolerance_px) {
  for (std::size_t level = 0; level + 1 < kSphereDetail.size(); ++level) {
    const double sides = kSphereDetail[level][1];
    if (radius_px * (1.0 - std::cos(kPi / sides)) <= tolerance_px) return level;
  }
  return kSphereDetail.size() - 1;
}

MeshData BoxMesh() {
  MeshData m;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n(axis) = sign;
      const Eigen::Vector3d u = Eigen::Vector3d::Unit((axis + 1) % 3) * 0.5;
      const Eigen::Vector3d v = Eigen::Vector3d::Unit((axis + 2) % 3) * 0.5;
      const auto base = static_cast<std::uint32_t>(m.vertices.size());
      const Eigen::Vector3d c = 0.5 * n;
      m.Add(c - u - v, n);
      m.Add(c + u - v, n);
      m.Add(c + u + v, n);
      m.Add(c - u + v, n);
      m.Triangle(base, base + 1, base + 2);
      m.Triangle(base, base + 2, base + 3);
    }
  }
  return m;
}

MeshData CylinderMesh(int slices) {
  MeshData m;
  for (int j = 0; j <= slices; ++j) {
    const double phi = 2 * kPi * j / slices;
    const Eigen::Vector3d r(std::cos(phi), std::sin(phi), 0);
    m.Add(r + Eigen::Vector3d(0, 0, -0.5), r);
    m.Add(r + Eigen::Vector3d(0, 0, 0.5), r);
  }
  for (int j = 0; j < slices; ++j) {
    const auto a = static_cast<std::uint32_t>(2 * j);
    m.Triangle(a, a + 2, a + 1);
    m.Triangle(a + 1, a + 2, a + 3);
  }
  for (double z : {-0.5, 0.5}) {
    const Eigen::Vector3d n(0, 0, z > 0 ? 1.0 : -1.0);
    const auto centre = static_cast<std::uint32_t>(m.vertices.size());
    m.Add(Eigen::Vector3d(0, 0, z), n);
    for (int j = 0; j <= slices; ++j) {
      const double phi = 2 * kPi * j / slices;
      m.Add(Eigen::Vector3d(std::cos(phi), std::sin(phi), z), n);
    }
    for (int j = 0; j < slices; ++j) {
      m.Triangle(centre, centre + 1 + static_cast<std::uint32_t>(j),
                 centre + 2 + static_cast<std::uint32_t>(j));
    }
  }
  return m;
}

MeshData FloorMesh() {
  MeshData m;
  const Eigen::Vector3d n(0, 0, 1);
  m.Add({-0.5, -0.5, 0}, n);
  m.Add({0.5, -0.5, 0}, n);
  m.Add({0.5, 0.5, 0}, n);
  m.Add({-0.5, 0.5, 0}, n);
  m.Triangle(0, 1, 2);
  m.Triangle(0, 2, 3);
  return m;
}

// ---------------------------------------------------------------------------------------------
// Shaders.

// Lambertian lighting per vertex (Gouraud): the meshes are fine enough for smooth spheres,
// and it keeps llvmpipe's per-pixel work to a colour interpolation and the floor's checker.
constexpr const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_model;
uniform mat4 u_view_projection;
uniform mat3 u_normal_matrix;
uniform vec3 u_colour;
uniform float u_ambient;
uniform int u_num_lights;
uniform vec3 u_light_direction[4];
uniform vec3 u_light_colour[4];
out vec3 v_light;
out vec2 v_floor;
void main() {
  vec4 world = u_model * vec4(a_position, 1.0);
  vec3 n = normalize(u_normal_matrix * a_normal);
  vec3 light = vec3(u_ambient);
  for (int i = 0; i < u_num_lights; ++i) {
    light += u_light_colour[i] * max(dot(n, u_light_direction[i]), 0.0);
  }
  v_light = light;
  v_floor = world.xy;
  gl_Position = u_view_projection * world;
}
)";

constexpr const char* kFragmentShader = R"(#version 330 core
in vec3 v_light;
in vec2 v_floor;
out vec4 o_colour;
uniform vec3 u_colour;
uniform vec3 u_colour_b;
uniform float u_tile;
uniform int u_checker;
void main() {
  vec3 base = u_colour;
  if (u_checker == 1) {
    ivec2 cell = ivec2(floor(v_floor / u_tile));
    if (((cell.x + cell.y) & 1) == 1) base = u_colour_b;
  }
  o_colour = vec4(min(base * v_light, vec3(1.0)), 1.0);
}
)";

GLuint Compile(GLenum type, const char* source) {
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    std::array<char, 2048> log{};
    glGetShaderInfoLog(shader, static_cast<GLsizei>(log.size()), nullptr, log.data());
    glDeleteShader(shader);
    throw std::runtime_error(fmt::format("renderer: shader does not compile: {}", log.data()));
  }
  return shader;
}

Eigen::Matrix4f ToFloat(const Eigen::Matrix4d& m) {
  return m.cast<float>();
}

}  // namespace

CameraView LookAtView(const Eigen::Vector3d& position, const Eigen::Vector3d& look_at, int width,
                      int height, double vertical_fov_deg) {
  CameraView view;
  const Eigen::Vector3d z = (look_at - position).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-9) x = Eigen::Vector3d::UnitX();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // image down: world up appears up
  view.X_WorldCamera.linear().col(0) = x;
  view.X_WorldCamera.linear().col(1) = y;
  view.X_WorldCamera.linear().col(2) = z;
  view.X_WorldCamera.translation() = position;
  view.intrinsics.width = width;
  view.intrinsics.height = height;
  view.intrinsics.fy = 0.5 * height / std::tan(0.5 * vertical_fov_deg * kPi / 180.0);
  view.intrinsics.fx = view.intrinsics.fy;
  view.intrinsics.cx = 0.5 * width;
  view.intrinsics.cy = 0.5 * height;
  view.near_m = 0.05;
  view.far_m = 50.0;
  return view;
}

CameraView WorldView(const SceneDescription& scene) {
  const WorldCameraConfig& c = scene.world_camera;
  return LookAtView({c.position[0], c.position[1], c.position[2]},
                    {c.look_at[0], c.look_at[1], c.look_at[2]}, c.width, c.height,
                    c.vertical_fov_deg);
}

CameraView EyeView(const SceneDescription& scene, const ScenePose& pose, int eye) {
  CameraView view;
  view.X_WorldCamera = pose.X_WorldCamera.at(static_cast<std::size_t>(eye));
  view.intrinsics = scene.eye_intrinsics;
  view.near_m = scene.cameras.near_m;
  view.far_m = scene.cameras.far_m;
  return view;
}

namespace {

/// Radius of a sphere about the shape's origin that holds the whole shape.
double BoundingRadius(const Shape& s) {
  switch (s.kind) {
    case ShapeKind::kBox:
      return 0.5 * s.size.norm();
    case ShapeKind::kSphere:
      return s.size.x();
    case ShapeKind::kCylinder:
      return std::hypot(s.size.x(), 0.5 * s.size.y());
    case ShapeKind::kCapsule:
      return s.size.x() + 0.5 * s.size.y();
  }
  return std::numeric_limits<double>::infinity();
}

/// The pyramid a camera sees, between its near and far planes, in the camera frame. Shapes
/// wholly outside it are not drawn: llvmpipe transforms every vertex of a draw before it clips,
/// and of the 19,000 triangles an eye drew, 6,000 were out of its view (torso, head, pole).
class ViewVolume {
 public:
  explicit ViewVolume(const CameraView& view)
      : X_CameraWorld_(view.X_WorldCamera.inverse()),
        near_(view.near_m),
        far_(view.far_m),
        focal_px_(std::max(view.intrinsics.fx, view.intrinsics.fy)) {
    const hal::CameraIntrinsics& k = view.intrinsics;
    // The image's outer pixel edges, u = −0.5 and u = width − 0.5 (likewise v), as planes
    // through the optical centre, inward normals.
    const auto plane = [](double a, double b, double c) {
      return Eigen::Vector3d(a, b, c).normalized();
    };
    sides_[0] = plane(k.fx, 0, k.cx + 0.5);
    sides_[1] = plane(-k.fx, 0, k.width - 0.5 - k.cx);
    sides_[2] = plane(0, k.fy, k.cy + 0.5);
    sides_[3] = plane(0, -k.fy, k.height - 0.5 - k.cy);
  }

  /// True when a sphere (centre in the world frame) lies wholly outside the volume.
  bool Excludes(const Eigen::Vector3d& centre_World, double radius) const {
    const Eigen::Vector3d c = X_CameraWorld_ * centre_World;
    if (c.z() < near_ - radius || c.z() > far_ + radius) return true;
    for (const Eigen::Vector3d& n : sides_) {
      if (n.dot(c) < -radius) return true;
    }
    return false;
  }

  /// A sphere's radius in the image, roughly (f · r / depth); infinite when the camera is
  /// within a radius of its front, where perspective enlarges its near side.
  double RadiusInPixels(const Eigen::Vector3d& centre_World, double radius) const {
    const double depth = (X_CameraWorld_ * centre_World).z() - radius;
    if (depth <= near_) return std::numeric_limits<double>::infinity();
    return focal_px_ * radius / depth;
  }

 private:
  Eigen::Isometry3d X_CameraWorld_;
  double near_, far_, focal_px_;
  std::array<Eigen::Vector3d, 4> sides_;
};

}  // namespace

struct Renderer::Impl {
  SceneDescription scene;
  EGLDisplay display{EGL_NO_DISPLAY};
  EGLContext context{EGL_NO_CONTEXT};
  EGLSurface pbuffer{EGL_NO_SURFACE};
  std::string description;
  GLuint program{0};
  struct Mesh {
    GLuint vao{0}, vbo{0}, ibo{0};
    GLsizei count{0};
  };
  std::array<Mesh, kSphereDetail.size()> spheres, caps;  ///< whole spheres, capsule ends
  Mesh box, cylinder, floor;
  struct Target {
    int width{0}, height{0};
    GLuint fbo{0}, colour{0}, depth{0};
    GLuint msaa_fbo{0}, msaa_colour{0}, msaa_depth{0};
  };
  std::vector<Target> targets;
  int samples{1};
  struct Uniforms {
    GLint model, view_projection, normal_matrix, colour, colour_b, tile, checker, ambient,
        num_lights, light_direction, light_colour;
  } u{};

  void MakeCurrent() {
    if (eglGetCurrentContext() == context) return;
    if (eglMakeCurrent(display, pbuffer, pbuffer, context) != EGL_TRUE) {
      throw std::runtime_error(
          EglError("renderer: eglMakeCurrent (is the renderer in use on "
                   "another thread?)"));
    }
  }
  void Release() { eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }

  Mesh Upload(const MeshData& data) {
    Mesh mesh;
    glGenVertexArrays(1, &mesh.vao);
    glBindVertexArray(mesh.vao);
    glGenBuffers(1, &mesh.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, mesh.vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.vertices.size() * sizeof(Vertex)),
                 data.vertices.data(), GL_STATIC_DRAW);
    glGenBuffers(1, &mesh.ibo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, mesh.ibo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                 static_cast<GLsizeiptr>(data.indices.size() * sizeof(std::uint32_t)),
                 data.indices.data(), GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                          reinterpret_cast<const void*>(offsetof(Vertex, n)));
    glBindVertexArray(0);
    mesh.count = static_cast<GLsizei>(data.indices.size());
    return mesh;
  }

  const Target& TargetFor(int width, int height) {
    for (const Target& t : targets) {
      if (t.width == width && t.height == height) return t;
    }
    Target t;
    t.width = width;
    t.height = height;
    auto make = [&](GLuint* fbo, GLuint* colour, GLuint* depth, int s) {
      glGenFramebuffers(1, fbo);
      glBindFramebuffer(GL_FRAMEBUFFER, *fbo);
      glGenRenderbuffers(1, colour);
      glBindRenderbuffer(GL_RENDERBUFFER, *colour);
      glRenderbufferStorageMultisample(GL_RENDERBUFFER, s, GL_RGBA8, width, height);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, *colour);
      glGenRenderbuffers(1, depth);
      glBindRenderbuffer(GL_RENDERBUFFER, *depth);
      glRenderbufferStorageMultisample(GL_RENDERBUFFER, s, GL_DEPTH_COMPONENT24, width, height);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, *depth);
      const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
      if (status != GL_FRAMEBUFFER_COMPLETE) {
        throw std::runtime_error(
            fmt::format("renderer: framebuffer {}×{} ({} samples) incomplete "
                        "(0x{:x})",
                        width, height, s, status));
      }
    };
    make(&t.fbo, &t.colour, &t.depth, 0);
    if (samples > 1) make(&t.msaa_fbo, &t.msaa_colour, &t.msaa_depth, samples);
    targets.push_back(t);
    return targets.back();
  }

  void Draw(const Mesh& mesh, const Eigen::Matrix4d& model, const Colour& colour) {
    const Eigen::Matrix4f m = ToFloat(model);
    const Eigen::Matrix3f normal = model.topLeftCorner<3, 3>().inverse().transpose().cast<float>();
    glUniformMatrix4fv(u.model, 1, GL_FALSE, m.data());
    glUniformMatrix3fv(u.normal_matrix, 1, GL_FALSE, normal.data());
    glUniform3f(u.colour, static_cast<float>(colour.r), static_cast<float>(colour.g),
                static_cast<float>(colour.b));
    glBindVertexArray(mesh.vao);
    glDrawElements(GL_TRIANGLES, mesh.count, GL_UNSIGNED_INT, nullptr);
  }

  /// `radius_px`: the shape's bounding sphere's radius in the image (infinite when the
  /// camera is close to it), which picks the spheres' tessellation.
  void DrawShape(const Shape& s, const Eigen::Isometry3d& X_WorldShape, double radius_px) {
    Eigen::Matrix4d M = X_WorldShape.matrix();
    const double r = s.size.x();
    switch (s.kind) {
      case ShapeKind::kBox:
        Draw(box, M * Eigen::Vector4d(s.size.x(), s.size.y(), s.size.z(), 1).asDiagonal(),
             s.colour);
        break;
      case ShapeKind::kSphere:
        Draw(spheres[SphereDetailFor(radius_px, OutlineTolerancePx(s.role))],
             M * Eigen::Vector4d(r, r, r, 1).asDiagonal(), s.colour);
        break;
      case ShapeKind::kCylinder:
        Draw(cylinder, M * Eigen::Vector4d(r, r, s.size.y(), 1).asDiagonal(), s.colour);
        break;
      case ShapeKind::kCapsule: {
        Draw(cylinder, M * Eigen::Vector4d(r, r, s.size.y(), 1).asDiagonal(), s.colour);
        const Mesh& cap =
            caps[SphereDetailFor(radius_px * r / BoundingRadius(s), OutlineTolerancePx(s.role))];
        for (double end : {-0.5, 0.5}) {
          // Each end's half sphere faces out of the cylinder (turned over about x at −z).
          Eigen::Isometry3d X = X_WorldShape * Eigen::Translation3d(0, 0, end * s.size.y());
          if (end < 0) X.rotate(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()));
          Draw(cap, X.matrix() * Eigen::Vector4d(r, r, r, 1).asDiagonal(), s.colour);
        }
        break;
      }
    }
  }

  void RenderOne(const ScenePose& pose, const CameraView& view, cv::Mat* image) {
    const hal::CameraIntrinsics& k = view.intrinsics;
    const int w = k.width, h = k.height;
    const Target& t = TargetFor(w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, samples > 1 ? t.msaa_fbo : t.fbo);
    glViewport(0, 0, w, h);
    const Colour& bg = scene.lighting.background;
    glClearColor(static_cast<float>(bg.r), static_cast<float>(bg.g), static_cast<float>(bg.b), 1.f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glEnable(GL_CULL_FACE);
    glCullFace(GL_BACK);
    glFrontFace(GL_CW);
    glUseProgram(program);

    // OpenCV camera → GL eye coordinates (y up, looking along −z), then a projection that puts
    // OpenCV's pixel centre u = i at window x = i + 0.5 (and v = j at row j from the top).
    Eigen::Matrix4d flip = Eigen::Vector4d(1, -1, -1, 1).asDiagonal();
    const Eigen::Matrix4d view_m = flip * view.X_WorldCamera.inverse().matrix();
    const double n = view.near_m, f = view.far_m;
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    P(0, 0) = 2.0 * k.fx / w;
    P(0, 2) = 1.0 - 2.0 * (k.cx + 0.5) / w;
    // Rows are read bottom-up, so draw the image upside down (clip y negated; the winding
    // flips with it) to read it top-down without a copy.
    P(1, 1) = -2.0 * k.fy / h;
    P(1, 2) = -(2.0 * (k.cy + 0.5) / h - 1.0);
    P(2, 2) = -(f + n) / (f - n);
    P(2, 3) = -2.0 * f * n / (f - n);
    P(3, 2) = -1.0;
    const Eigen::Matrix4f vp = ToFloat(P * view_m);
    glUniformMatrix4fv(u.view_projection, 1, GL_FALSE, vp.data());

    const LightingConfig& L = scene.lighting;
    std::array<float, 12> dirs{}, colours{};
    const int num_lights = static_cast<int>(std::min<std::size_t>(L.lights.size(), 4));
    for (int i = 0; i < num_lights; ++i) {
      const LightConfig& l = L.lights[static_cast<std::size_t>(i)];
      const Eigen::Vector3d d =
          Eigen::Vector3d(l.direction[0], l.direction[1], l.direction[2]).normalized();
      for (int c = 0; c < 3; ++c)
        dirs[static_cast<std::size_t>(3 * i + c)] = static_cast<float>(d(c));
      colours[static_cast<std::size_t>(3 * i)] = static_cast<float>(l.diffuse * l.colour.r);
      colours[static_cast<std::size_t>(3 * i + 1)] = static_cast<float>(l.diffuse * l.colour.g);
      colours[static_cast<std::size_t>(3 * i + 2)] = static_cast<float>(l.diffuse * l.colour.b);
    }
    glUniform1f(u.ambient, static_cast<float>(L.ambient));
    glUniform1i(u.num_lights, num_lights);
    glUniform3fv(u.light_direction, 4, dirs.data());
    glUniform3fv(u.light_colour, 4, colours.data());

    const ViewVolume volume(view);
    for (const SceneShape& s : scene.shapes) {
      const Eigen::Isometry3d X =
          s.body < 0 ? s.shape.X_FrameShape
                     : pose.X_WorldBody.at(static_cast<std::size_t>(s.body)) * s.shape.X_FrameShape;
      const double radius = BoundingRadius(s.shape);
      if (volume.Excludes(X.translation(), radius)) continue;
      DrawShape(s.shape, X, volume.RadiusInPixels(X.translation(), radius));
    }

    // The floor after the shapes (with the depth test the order does not change the image):
    // the samples they hide need no shading.
    const FloorConfig& F = scene.floor;
    glUniform1i(u.checker, F.tile_m > 0.0 ? 1 : 0);
    glUniform1f(u.tile, static_cast<float>(F.tile_m > 0.0 ? F.tile_m : 1.0));
    glUniform3f(u.colour_b, static_cast<float>(F.colour_b.r), static_cast<float>(F.colour_b.g),
                static_cast<float>(F.colour_b.b));
    Draw(floor, Eigen::Vector4d(60, 60, 1, 1).asDiagonal(), F.colour_a);
    glUniform1i(u.checker, 0);

    if (samples > 1) {
      glBindFramebuffer(GL_READ_FRAMEBUFFER, t.msaa_fbo);
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, t.fbo);
      glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    }
    glBindFramebuffer(GL_READ_FRAMEBUFFER, t.fbo);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    image->create(h, w, CV_8UC3);
    glReadPixels(0, 0, w, h, GL_BGR, GL_UNSIGNED_BYTE, image->data);
    const GLenum error = glGetError();
    if (error != GL_NO_ERROR) {
      throw std::runtime_error(fmt::format("renderer: OpenGL error 0x{:x} while rendering", error));
    }
  }
};

Renderer::Renderer(const SceneDescription& scene) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.scene = scene;
  std::string platform;
  m.display = AcquireDisplay(&platform);
  try {
    if (eglBindAPI(EGL_OPENGL_API) != EGL_TRUE) throw std::runtime_error(EglError("eglBindAPI"));
    const EGLint config_attributes[] = {EGL_SURFACE_TYPE,
                                        EGL_PBUFFER_BIT,
                                        EGL_RENDERABLE_TYPE,
                                        EGL_OPENGL_BIT,
                                        EGL_RED_SIZE,
                                        8,
                                        EGL_GREEN_SIZE,
                                        8,
                                        EGL_BLUE_SIZE,
                                        8,
                                        EGL_NONE};
    EGLConfig config = nullptr;
    EGLint num_configs = 0;
    if (eglChooseConfig(m.display, config_attributes, &config, 1, &num_configs) != EGL_TRUE ||
        num_configs == 0) {
      throw std::runtime_error("renderer: no EGL config with OpenGL and pbuffers");
    }
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION,
                                         3,
                                         EGL_CONTEXT_MINOR_VERSION,
                                         3,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                         EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_NONE};
    m.context = eglCreateContext(m.display, config, EGL_NO_CONTEXT, context_attributes);
    if (m.context == EGL_NO_CONTEXT) {
      throw std::runtime_error(EglError("renderer: eglCreateContext (OpenGL 3.3 core)"));
    }
    // Framebuffer objects do the rendering; a surface is only needed where the driver cannot
    // make a context current without one.
    if (!HasExtension(eglQueryString(m.display, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context")) {
      const EGLint pbuffer_attributes[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      m.pbuffer = eglCreatePbufferSurface(m.display, config, pbuffer_attributes);
      if (m.pbuffer == EGL_NO_SURFACE)
        throw std::runtime_error(EglError("eglCreatePbufferSurface"));
    }
    m.MakeCurrent();
    m.description = fmt::format("{} (OpenGL {}, EGL platform {})",
                                reinterpret_cast<const char*>(glGetString(GL_RENDERER)),
                                reinterpret_cast<const char*>(glGetString(GL_VERSION)), platform);
    GLint max_samples = 1;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    m.samples = std::clamp(scene.cameras.msaa_samples, 1, std::max(1, max_samples));

    const GLuint vs = Compile(GL_VERTEX_SHADER, kVertexShader);
    const GLuint fs = Compile(GL_FRAGMENT_SHADER, kFragmentShader);
    m.program = glCreateProgram();
    glAttachShader(m.program, vs);
    glAttachShader(m.program, fs);
    glLinkProgram(m.program);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint linked = GL_FALSE;
    glGetProgramiv(m.program, GL_LINK_STATUS, &linked);
    if (linked != GL_TRUE) throw std::runtime_error("renderer: shader program does not link");
    auto loc = [&](const char* name) { return glGetUniformLocation(m.program, name); };
    m.u = {loc("u_model"),          loc("u_view_projection"),
           loc("u_normal_matrix"),  loc("u_colour"),
           loc("u_colour_b"),       loc("u_tile"),
           loc("u_checker"),        loc("u_ambient"),
           loc("u_num_lights"),     loc("u_light_direction[0]"),
           loc("u_light_colour[0]")};
    for (std::size_t level = 0; level < kSphereDetail.size(); ++level) {
      const auto [stacks, slices] = kSphereDetail[level];
      m.spheres[level] = m.Upload(SphereMesh(stacks, slices));
      m.caps[level] = m.Upload(SphereMesh(stacks, slices, /*upper_half_only=*/true));
    }
    m.box = m.Upload(BoxMesh());
    m.cylinder = m.Upload(CylinderMesh(32));
    m.floor = m.Upload(FloorMesh());
    const GLenum error = glGetError();
    if (error != GL_NO_ERROR) {
      throw std::runtime_error(fmt::format("renderer: OpenGL error 0x{:x} during set-up", error));
    }
    m.Release();
  } catch (...) {
    if (m.context != EGL_NO_CONTEXT) {
      m.Release();
      eglDestroyContext(m.display, m.context);
    }
    if (m.pbuffer != EGL_NO_SURFACE) eglDestroySurface(m.display, m.pbuffer);
    ReleaseDisplay();
    throw;
  }
}

Renderer::~Renderer() {
  Impl& m = *impl_;
  try {
    m.MakeCurrent();
    for (const Impl::Target& t : m.targets) {
      for (GLuint fbo : {t.fbo, t.msaa_fbo}) {
        if (fbo != 0) glDeleteFramebuffers(1, &fbo);
      }
      for (GLuint rb : {t.colour, t.depth, t.msaa_colour, t.msaa_depth}) {
        if (rb != 0) glDeleteRenderbuffers(1, &rb);
      }
    }
    std::vector<const Impl::Mesh*> meshes{&m.box, &m.cylinder, &m.floor};
    for (std::size_t level = 0; level < kSphereDetail.size(); ++level) {
      meshes.push_back(&m.spheres[level]);
      meshes.push_back(&m.caps[level]);
    }
    for (const Impl::Mesh* mesh : meshes) {
      glDeleteBuffers(1, &mesh->vbo);
      glDeleteBuffers(1, &mesh->ibo);
      glDeleteVertexArrays(1, &mesh->vao);
    }
    glDeleteProgram(m.program);
  } catch (const std::exception&) {
    // The context is current elsewhere; destroying it frees its objects anyway.
  }
  m.Release();
  eglDestroyContext(m.display, m.context);
  if (m.pbuffer != EGL_NO_SURFACE) eglDestroySurface(m.display, m.pbuffer);
  ReleaseDisplay();
}

void Renderer::Render(const ScenePose& pose, const CameraView& view, cv::Mat* image) {
  impl_->MakeCurrent();
  try {
    impl_->RenderOne(pose, view, image);
  } catch (...) {
    impl_->Release();
    throw;
  }
  impl_->Release();
}

void Renderer::RenderStereo(const ScenePose& pose, cv::Mat* left, cv::Mat* right) {
  impl_->MakeCurrent();
  try {
    impl_->RenderOne(pose, EyeView(impl_->scene, pose, 0), left);
    impl_->RenderOne(pose, EyeView(impl_->scene, pose, 1), right);
  } catch (...) {
    impl_->Release();
    throw;
  }
  impl_->Release();
}

const std::string& Renderer::description() const {
  return impl_->description;
}

}  // namespace cubreach::sim
