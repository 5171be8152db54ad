// The stick-figure player of `gait report` and the learner's dashboard: plays an episode's
// frames (gait_actor::evaluate::animation, lengths in mm) in an SVG, the camera following the
// first figure's pelvis. Plain JavaScript, nothing fetched.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
// Half the width of the view and its height above the ground, m.
const HALF_WIDTH_M = 1.5;
const HEIGHT_M = 2.1;

function svgElement(name, attributes) {
  const element = document.createElementNS(SVG_NS, name);
  for (const [key, value] of Object.entries(attributes)) element.setAttribute(key, value);
  return element;
}

// Muscle colour at activation a (0..1): blue to red, as palette::activation_colour.
function activationColour(a) {
  const red = Math.round(255 * Math.min(1, Math.max(0, a)));
  return `rgb(${red},0,${255 - red})`;
}

function pointList(values, from) {
  const points = [];
  for (let k = from; k + 1 < values.length; k += 2) {
    points.push(`${values[k] / 1000},${-values[k + 1] / 1000}`);
  }
  return points.join(" ");
}

function drawFigure(group, figure, palette, dashed) {
  const dash = dashed ? { "stroke-dasharray": "0.03 0.02" } : {};
  for (const [side, ...outline] of figure.f) {
    group.appendChild(svgElement("polygon", {
      points: pointList(outline, 0), fill: "none", stroke: palette[side],
      "stroke-width": 0.012, ...dash,
    }));
  }
  for (const [side, x1, y1, x2, y2] of figure.b) {
    group.appendChild(svgElement("line", {
      x1: x1 / 1000, y1: -y1 / 1000, x2: x2 / 1000, y2: -y2 / 1000,
      stroke: palette[side], "stroke-width": 0.025, "stroke-linecap": "round", ...dash,
    }));
  }
  if (figure.h) {
    const [x, y, r] = figure.h;
    group.appendChild(svgElement("circle", {
      cx: x / 1000, cy: -y / 1000, r: r / 1000, fill: "none", stroke: palette[1],
      "stroke-width": 0.02, ...dash,
    }));
  }
  for (const [, activation, ...path] of figure.m) {
    group.appendChild(svgElement("polyline", {
      points: pointList(path, 0), fill: "none", stroke: activationColour(activation / 100),
      "stroke-width": 0.012,
    }));
  }
}

// Mounts a player in `root` (an element holding an <svg>, a button, a range input, a loop
// checkbox, a speed select and a time label, as animation::player_html writes) and returns
// its `load(data)`. Without the loop it stops at the last frame; play starts it again.
function mountStickPlayer(root) {
  const svg = root.querySelector("svg");
  const button = root.querySelector("button");
  const slider = root.querySelector("input[type=range]");
  const looping = root.querySelector("input[type=checkbox]");
  const speed = root.querySelector("select");
  const label = root.querySelector(".player-time");
  let data = null;
  let frame = 0;
  let playing = true;
  let timer = null;

  function draw() {
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    if (!data || data.frames.length === 0) return;
    const figures = data.frames[frame];
    const centre = figures[0].r[0] / 1000;
    const ground = data.ground_y_mm / 1000;
    svg.setAttribute("viewBox",
      `${centre - HALF_WIDTH_M} ${-(ground + HEIGHT_M)} ${2 * HALF_WIDTH_M} ${HEIGHT_M + 0.15}`);
    svg.setAttribute("data-frame", String(frame));
    const scene = svgElement("g", {});
    scene.appendChild(svgElement("line", {
      x1: centre - HALF_WIDTH_M, y1: -ground, x2: centre + HALF_WIDTH_M, y2: -ground,
      stroke: "#555", "stroke-width": 0.01,
    }));
    // Ticks every 0.5 m show the progression while the camera follows the body.
    for (let x = Math.ceil((centre - HALF_WIDTH_M) * 2) / 2; x <= centre + HALF_WIDTH_M; x += 0.5) {
      scene.appendChild(svgElement("line", {
        x1: x, y1: -ground, x2: x, y2: -ground + 0.05, stroke: "#555", "stroke-width": 0.008,
      }));
    }
    // The reference behind the policy.
    for (let k = figures.length - 1; k >= 0; k--) {
      if (figures[k]) drawFigure(scene, figures[k], data.palettes[k], k > 0);
    }
    if (data.ball) {
      const [x, y] = data.ball[frame];
      scene.appendChild(svgElement("circle", {
        cx: x / 1000, cy: -y / 1000, r: data.ball_radius_mm / 1000, fill: "#444",
      }));
    }
    svg.appendChild(scene);
    slider.value = String(frame);
    label.textContent = `t = ${(frame * data.dt_s).toFixed(2)} s of ${
      ((data.frames.length - 1) * data.dt_s).toFixed(2)} s`;
  }

  function schedule() {
    clearTimeout(timer);
    if (playing && data && data.frames.length > 1) {
      timer = setTimeout(() => {
        if (frame + 1 < data.frames.length || looping.checked) {
          frame = (frame + 1) % data.frames.length;
          draw();
          schedule();
        } else {
          playing = false;
          button.textContent = "play";
        }
      }, (1000 * data.dt_s) / Number(speed.value));
    }
  }

  button.addEventListener("click", () => {
    playing = !playing;
    if (playing && data && frame + 1 >= data.frames.length) {
      frame = 0;
      draw();
    }
    button.textContent = playing ? "pause" : "play";
    schedule();
  });
  slider.addEventListener("input", () => {
    frame = Number(slider.value);
    draw();
  });
  speed.addEventListener("change", schedule);

  return {
    load(next) {
      data = next;
      frame = 0;
      playing = true;
      button.textContent = "pause";
      slider.max = String(Math.max(0, data.frames.length - 1));
      draw();
      schedule();
    },
  };
}
